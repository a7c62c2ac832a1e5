"""The annotation app's JSON API (FastAPI's TestClient), its store under concurrency, and its safety rules."""
from __future__ import annotations

import json
import multiprocessing
from concurrent.futures import ThreadPoolExecutor

import cv2
import httpx
import numpy as np
import pytest
from fastapi.testclient import TestClient

from annotation.app import create_app
from annotation.regions import brush_polygons
from annotation.scenes import scenes_from_run, scenes_from_source
from annotation.server import access, is_loopback, running_server
from annotation.status import set_status
from annotation.store import AnnotationStore, default_set_name, find_annotations, set_dir
from annotation_fakes import BOXES, SIZE, write_run_of, write_scene_json
from evaluation.annotations import agreement, parse_annotation, rasterise, read_annotations
from warehouse.errors import UserError

H, W = SIZE
TRIANGLE = [[10, 10], [100, 12], [50, 90]]


@pytest.fixture(scope="module")
def source(tmp_path_factory):
    return write_scene_json(tmp_path_factory.mktemp("scenes"))


@pytest.fixture(scope="module")
def scene_set(source):
    return scenes_from_source(source)


@pytest.fixture
def store(tmp_path, scene_set):
    return AnnotationStore(tmp_path / "annotations" / "demo", scene_set.types)


@pytest.fixture
def client(scene_set, store):
    return TestClient(create_app(scene_set, store, set_name="demo"))


def line(scene="0001", who="ana", risk=True, kind="fire", regions=None):
    return {"scene_id": scene, "annotator": who, "risk": risk, "type": kind,
            "regions": ([TRIANGLE] if risk else []) if regions is None else regions}


def test_scenes_are_listed_with_sizes_and_pictures(client):
    out = client.get("/api/scenes").json()
    assert out["set"] == "demo" and out["types"] == ["cut", "fire", "fall"] and out["show_model"] is False
    assert [s["scene_id"] for s in out["scenes"]] == list(BOXES)
    first = out["scenes"][0]
    assert (first["width"], first["height"], first["image"]) == (W, H, "/api/scenes/0/image")
    assert "model" not in first                                   # the model's maps are hidden by default
    picture = client.get(first["image"])
    assert picture.headers["content-type"] == "image/jpeg"
    rgb = cv2.imdecode(np.frombuffer(picture.content, np.uint8), cv2.IMREAD_COLOR)
    assert rgb.shape == (H, W, 3)
    x0, y0, x1, y1 = BOXES["0001"]          # the box painted (200, 60, 40) RGB survives the JPEG
    assert np.abs(rgb[(y0 + y1) // 2, (x0 + x1) // 2].astype(int) - (40, 60, 200)).max() < 12
    page = client.get("/")
    assert page.status_code == 200 and 'id="canvas"' in page.text and "cdn" not in page.text.lower()
    assert client.get("/static/app.js").headers["content-type"].startswith("text/javascript")


def test_a_save_is_one_design_line_replaced_by_a_later_save(client, store):
    saved = client.post("/api/annotations", json=line()).json()
    assert saved == {"scene_id": "0001", "annotator": "ana", "risk": True, "type": "fire",
                     "regions": [[[10.0, 10.0], [100.0, 12.0], [50.0, 90.0]]]}
    client.post("/api/annotations", json=line("0002", "ana", False, "none"))
    client.post("/api/annotations", json=line("0001", "ben", True, "cut"))
    again = client.post("/api/annotations", json=line("0001", "ana", True, "cut", [TRIANGLE, [[0, 0], [5, 0], [5, 5]]]))
    assert again.status_code == 200
    rows = [json.loads(x) for x in store.path.read_text().splitlines()]
    assert [(r["scene_id"], r["annotator"], r["type"]) for r in rows] == [("0001", "ana", "cut"), ("0002", "ana", "none"),
                                                                          ("0001", "ben", "cut")]
    assert len(rows[0]["regions"]) == 2
    assert len(read_annotations(store.path, ("cut", "fire", "fall"))) == 3     # what evaluate and the report read
    mine = client.get("/api/annotations", params={"annotator": "ana"}).json()
    assert [r["scene_id"] for r in mine["annotations"]] == ["0001", "0002"]
    assert (mine["done"], mine["scenes"], mine["resume"]) == (2, 4, 2)        # resumes at the first scene not done
    assert client.get("/api/annotations", params={"annotator": "ben"}).json()["resume"] == 1
    assert client.get("/api/annotations", params={"annotator": "cleo"}).json()["resume"] == 0
    assert len(client.get("/api/annotations").json()["annotations"]) == 3


def test_status_counts_annotators_and_fleiss_kappa(client, store):
    for who, risky in (("ana", (1, 1, 0)), ("ben", (1, 0, 0)), ("cleo", (1, 1, 1))):
        for sid, r in zip(list(BOXES)[:3], risky):
            client.post("/api/annotations", json=line(sid, who, bool(r), "fire" if r else "none"))
    out = client.get("/api/status").json()
    assert out["lines"] == 9 and out["scenes_annotated"] == 3
    assert out["annotators"] == [{"name": "ana", "scenes": 3}, {"name": "ben", "scenes": 3}, {"name": "cleo", "scenes": 3}]
    expected = agreement([parse_annotation(r, ("cut", "fire", "fall")) for r in store.rows()], ("cut", "fire", "fall"))
    assert out["agreement"]["fleiss_kappa_risk"] == pytest.approx(expected["fleiss_kappa_risk"])
    # by hand: scenes with (yes, no) votes (3,0), (2,1), (1,2): P̄ = (1 + 1/3 + 1/3)/3, p = (6/9, 3/9)
    p_bar, p_e = (1 + 1 / 3 + 1 / 3) / 3, (6 / 9) ** 2 + (3 / 9) ** 2
    assert out["agreement"]["fleiss_kappa_risk"] == pytest.approx((p_bar - p_e) / (1 - p_e))


BAD = [
    ("unknown scene", line(scene="../../etc/passwd"), 404),
    ("no annotator", {k: v for k, v in line().items() if k != "annotator"}, 422),
    ("blank annotator", line(who="  "), 422),
    ("risk with type none", line(kind="none"), 422),
    ("no risk with a type", line(risk=False, kind="fire"), 422),
    ("unknown type", line(kind="flood"), 422),
    ("two points", line(regions=[[[1, 1], [2, 2]]]), 422),
    ("point outside the image", line(regions=[[[1, 1], [W + 5, 2], [3, 3]]]), 422),
    ("negative point", line(regions=[[[-1, 1], [2, 2], [3, 3]]]), 422),
    ("not a number", line(regions=[[[1, "x"], [2, 2], [3, 3]]]), 422),
    ("unknown field", {**line(), "comment": "hi"}, 422),
    ("not an object", [line()], 422),
]


@pytest.mark.parametrize("name,body,status", BAD, ids=[b[0] for b in BAD])
def test_bad_annotations_get_a_4xx_with_one_sentence(client, store, name, body, status):
    response = client.post("/api/annotations", json=body)
    assert response.status_code == status, response.text
    error = response.json()["error"]
    assert list(response.json()) == ["error"] and error.endswith(".") and "Traceback" not in error and "\n" not in error
    assert not store.path.exists()


def test_non_finite_points_are_refused(client, store):
    for value in ("NaN", "Infinity"):
        body = json.dumps(line()).replace("[10, 10]", f"[{value}, 10]")
        response = client.post("/api/annotations", content=body, headers={"content-type": "application/json"})
        assert response.status_code == 422 and "finite" in response.json()["error"]
    assert not store.path.exists()


def test_transport_errors_are_json_sentences(scene_set, store):
    client = TestClient(create_app(scene_set, store, set_name="demo", max_body=2000))
    cases = [
        client.post("/api/annotations", content=json.dumps(line()), headers={"content-type": "text/plain"}),   # 415
        client.post("/api/annotations", content=b"{not json", headers={"content-type": "application/json"}),    # 400
        client.post("/api/annotations", json=line(regions=[[[1, 1]] * 400])),                                    # 413
        client.get("/api/scenes/9/image"),                                                                       # 404
        client.get("/api/scenes/x/image"),                                                                       # 422
        client.get("/static/../annotation/app.py"),                                                              # 404
        client.get("/static/index.html"),                                                                        # 404
        client.delete("/api/annotations"),                                                                       # 405
        client.get("/api/scenes/0/model/fire"),                                                                  # 403
    ]
    assert [r.status_code for r in cases] == [415, 400, 413, 404, 422, 404, 404, 405, 403]
    for r in cases:
        assert list(r.json()) == ["error"] and r.json()["error"].endswith(".")
    assert not store.path.exists()


def test_a_token_is_required_on_every_request(scene_set, store):
    client = TestClient(create_app(scene_set, store, set_name="demo", token="s3cret-token"))
    for path in ("/", "/static/app.js", "/api/scenes", "/api/scenes/0/image", "/api/annotations"):
        response = client.get(path)
        assert response.status_code == 401 and "token" in response.json()["error"]
    assert client.post("/api/annotations", json=line()).status_code == 401
    assert client.get("/api/scenes", headers={"Authorization": "Bearer wrong-token"}).status_code == 401
    assert client.get("/api/scenes", headers={"Authorization": "Bearer s3cret-token"}).status_code == 200
    page = client.get("/?token=s3cret-token")         # the printed URL: the page then works from its cookie
    assert page.status_code == 200 and "homerisk_token" in page.headers["set-cookie"]
    assert "httponly" in page.headers["set-cookie"].lower()
    assert client.post("/api/annotations", json=line()).status_code == 200
    assert store.path.read_text().count("\n") == 1


def test_loopback_servers_refuse_foreign_host_headers(scene_set, store):
    token, hosts = access("127.0.0.1", None)
    assert token is None
    client = TestClient(create_app(scene_set, store, set_name="demo", allowed_hosts=hosts), base_url="http://127.0.0.1:8123")
    assert client.get("/api/scenes").status_code == 200
    assert client.get("/api/scenes", headers={"host": "localhost:8123"}).status_code == 200
    assert client.get("/api/scenes", headers={"host": "attacker.example:8123"}).status_code == 400


def test_non_loopback_hosts_get_a_token():
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost") and is_loopback("127.1.2.3")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.10")
    token, hosts = access("0.0.0.0", None)
    assert token and len(token) >= 20 and hosts is None
    assert access("0.0.0.0", "my-own-token")[0] == "my-own-token"
    with pytest.raises(UserError):
        access("0.0.0.0", "short")


def test_brush_strokes_become_polygons_covering_the_painted_pixels(client):
    stroke = [[40, 50], [80, 60], [120, 100]]
    out = client.post("/api/brush", json={"scene_id": "0001", "radius": 6, "strokes": [stroke, [[250, 200]]]}).json()
    assert len(out["regions"]) == 2                   # two separate blobs → two contours
    painted = np.zeros((H, W), np.uint8)
    cv2.polylines(painted, [np.array(stroke, np.int32).reshape(-1, 1, 2)], False, 1, thickness=12)
    cv2.circle(painted, (250, 200), 6, 1, -1)
    mask = rasterise(out["regions"], H, W)
    iou = (mask & painted).sum() / (mask | painted).sum()
    assert iou > 0.9, iou
    assert brush_polygons([[[5, 5]]], 2, W, H)        # a single dab is a polygon too
    bad = client.post("/api/brush", json={"scene_id": "0001", "radius": 0, "strokes": [stroke]})
    assert bad.status_code == 422 and "radius" in bad.json()["error"]
    assert client.post("/api/brush", json={"scene_id": "nope", "radius": 3, "strokes": [stroke]}).status_code == 404


def test_a_run_reloads_its_source_and_shows_its_maps_only_on_request(source, tmp_path):
    run_dir = write_run_of(source, tmp_path / "scores")
    scenes = scenes_from_run(run_dir)
    assert [s.scene_id for s in scenes.scenes] == list(BOXES) and scenes.types == ("cut", "fire", "fall")
    store = AnnotationStore(tmp_path / "a" / "run-1", scenes.types)
    hidden = TestClient(create_app(scenes, store, set_name="run-1"))
    assert hidden.get("/api/scenes/0/model/fire").status_code == 403
    shown = TestClient(create_app(scenes, store, set_name="run-1", show_model=True))
    listing = shown.get("/api/scenes").json()
    assert listing["show_model"] and listing["scenes"][0]["model"]["fire"] == "/api/scenes/0/model/fire"
    png = cv2.imdecode(np.frombuffer(shown.get("/api/scenes/0/model/fire").content, np.uint8), cv2.IMREAD_UNCHANGED)
    assert png.shape == (H, W, 4)
    x0, y0, x1, y1 = BOXES["0001"]
    assert png[(y0 + y1) // 2, (x0 + x1) // 2, 3] > 150 and png[5, 5, 3] == 0     # alpha follows the map
    assert shown.get("/api/scenes/0/model/flood").status_code == 404


def test_the_saved_file_evaluates_unchanged(source, tmp_path):
    from evaluation.evaluate import evaluate_run

    run_dir = write_run_of(source, tmp_path / "scores")
    scenes = scenes_from_run(run_dir)
    store = AnnotationStore(tmp_path / "annotations" / "run-1", scenes.types)
    client = TestClient(create_app(scenes, store, set_name="run-1"))
    x0, y0, x1, y1 = BOXES["0001"]
    for who in ("ana", "ben", "cleo"):
        client.post("/api/annotations", json=line("0001", who, True, "fire", [[[x0, y0], [x1 - 1, y0], [x1 - 1, y1 - 1], [x0, y1 - 1]]]))
        client.post("/api/annotations", json=line("0003", who, False, "none"))
    assert find_annotations(tmp_path / "annotations", "run-1") == store.path
    out = evaluate_run(run_dir, store.path)
    assert out["scenes"] == 2 and out["agreement"]["annotators"] == 3
    iou = out["per_mode"]["paper"]["iou"]["after"]["mean"]
    assert iou == pytest.approx(1.0)              # the annotators' box is the stove's box, whose map is 0.8


def _post_all(url: str, rows: list[dict]) -> list[int]:
    with httpx.Client(base_url=url, timeout=30) as http, ThreadPoolExecutor(len(rows)) as pool:
        return list(pool.map(lambda r: http.post("/api/annotations", json=r).status_code, rows))


def test_twenty_concurrent_saves_from_five_annotators_lose_nothing(scene_set, store):
    """Through a live uvicorn server on loopback: 5 annotators × 4 scenes saved at once, then all 20 replaced at once."""
    who = ["ana", "ben", "cleo", "dan", "eve"]
    first = [line(sid, name, True, "fire") for name in who for sid in BOXES]
    second = [line(sid, name, True, "cut") for name in who for sid in BOXES]
    assert len(first) == len(second) == 20
    with running_server(create_app(scene_set, store, set_name="demo")) as url:
        assert _post_all(url, first) == [200] * 20
        saved = read_annotations(store.path, scene_set.types)
        assert len(saved) == 20 and {(a.scene_id, a.annotator) for a in saved} == {(s, n) for s in BOXES for n in who}
        assert _post_all(url, second) == [200] * 20
    saved = read_annotations(store.path, scene_set.types)
    assert len(saved) == 20 and {a.type for a in saved} == {"cut"}     # every later save replaced its line


def _save_many(folder: str, who: str, n: int) -> None:
    store = AnnotationStore(folder, ("cut", "fire", "fall"))
    for k in range(n):
        store.save({"scene_id": f"s{k:02d}", "annotator": who, "risk": False, "type": "none", "regions": []})


def test_two_processes_saving_at_once_lose_nothing(tmp_path):
    """The lock is a file lock: two servers on one set (or any two writers) keep every line."""
    folder = tmp_path / "annotations" / "shared"
    context = multiprocessing.get_context("spawn")
    workers = [context.Process(target=_save_many, args=(str(folder), who, 10)) for who in ("p1", "p2")]
    for w in workers:
        w.start()
    for w in workers:
        w.join(120)
        assert w.exitcode == 0
    saved = read_annotations(folder / "annotations.jsonl", ("cut", "fire", "fall"))
    assert len(saved) == 20 and {a.annotator for a in saved} == {"p1", "p2"}
    assert not list(folder.glob(".*.tmp"))             # no temporary file left behind


def test_set_names_never_leave_the_annotations_folder(tmp_path):
    assert set_dir(tmp_path, "frames") == tmp_path / "frames"
    for bad in ("..", "../x", "a/b", "", ".hidden", "x" * 101):
        with pytest.raises(UserError):
            set_dir(tmp_path, bad)
    assert default_set_name("../shared/data/nyu/nyu_depth_v2_labeled.mat") == "nyu_depth_v2_labeled"
    assert default_set_name("/data/my frames/") == "my_frames"


def test_a_damaged_file_is_refused_before_serving(tmp_path):
    store = AnnotationStore(tmp_path / "s", ("cut", "fire", "fall"))
    store.folder.mkdir(parents=True)
    store.path.write_text('{"scene_id": "a", "annotator": "x", "risk": true, "type": "none"}\n')
    with pytest.raises(UserError, match="line 1"):
        store.check()
    assert set_status(AnnotationStore(tmp_path / "t", ("cut",)), "t")["lines"] == 0


def test_an_unexpected_failure_is_a_500_sentence_without_a_trace(scene_set, store, monkeypatch, caplog):
    client = TestClient(create_app(scene_set, store, set_name="demo"))

    def broken(row):
        raise RuntimeError("disk on fire")
    monkeypatch.setattr(store, "save", broken)
    response = client.post("/api/annotations", json=line())
    assert response.status_code == 500
    assert response.json() == {"error": "The server failed on this request; its log says why."}
    assert "disk on fire" not in response.text and "disk on fire" in caplog.text     # in the server's log only
