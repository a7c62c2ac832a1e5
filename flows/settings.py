"""Configuration of fetch, rebuild and serve: ``$HOME/homerisk.toml``, then environment overrides.

```toml
[fetch]
neiss_url = "https://www.cpsc.gov/cgibin/NEISSQuery/Data/Archived%20Data/{year}/neiss{year}.xlsx"
attempts = 5            # tries per file (exponential back-off between them)
backoff_s = 1.0

[rebuild]
sources = ["neiss:2023"]          # fetched into the inbox before each rebuild (empty: no fetch)
cron = "0 3 * * *"                # the served deployment's schedule (UTC)
timezone = "UTC"

[rebuild.profiles]                # inbox naming rules: glob on the file name -> profile
"neiss[0-9][0-9][0-9][0-9].*" = "neiss"

[priors]                          # build parameters used by rebuild (priors.build.build_priors)
k = 1.0
min_share = 0.0005               # any build_priors keyword; unset ones take its defaults
```

Environment: ``HOMERISK_NEISS_URL`` (the ``{year}`` template), ``HOMERISK_REBUILD_CRON``,
``HOMERISK_REBUILD_SOURCES`` (comma-separated). Prefect-free: the CLI and the flows both read it.
"""
from __future__ import annotations

import fnmatch
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from warehouse.errors import UserError
from warehouse.fetch import NEISS_URL_ENV, NEISS_URL_TEMPLATE, FetchPolicy
from warehouse.home import Home

CONFIG_NAME = "homerisk.toml"
DEFAULT_CRON = "0 3 * * *"
#: Naming rules applied after a sidecar ``<file>.profile``; the first matching glob wins.
DEFAULT_PROFILE_RULES = {
    "neiss[0-9][0-9][0-9][0-9].*": "neiss",          # the CPSC yearly files (numeric codes)
    "*.neiss.*": "neiss",
    "*.neiss-decoded.*": "neiss-decoded",            # e.g. sample.neiss-decoded.csv
    "*.nite.*": "nite",
    "*.jikojoho.*": "jikojoho",
}
EXPORT_SUFFIXES = (".csv", ".tsv", ".txt", ".xlsx", ".xls", ".json")


@dataclass(frozen=True)
class Settings:
    neiss_url: str = NEISS_URL_TEMPLATE
    fetch_policy: FetchPolicy = FetchPolicy()
    sources: tuple[str, ...] = ()
    cron: str = DEFAULT_CRON
    timezone: str = "UTC"
    profile_rules: dict[str, str] = field(default_factory=lambda: dict(DEFAULT_PROFILE_RULES))
    build_params: dict = field(default_factory=dict)

    def profile_for(self, path: Path) -> str | None:
        """A sidecar ``<file>.profile`` (its first line), else the first naming rule that matches."""
        sidecar = path.with_name(path.name + ".profile")
        if sidecar.exists():
            text = sidecar.read_text(encoding="utf-8").strip().splitlines()
            if not text or not text[0].strip():
                raise UserError(f"The sidecar {sidecar} is empty; write the profile name or path in it.")
            value = text[0].strip()
            candidate = (sidecar.parent / value)
            return str(candidate) if value.endswith(".toml") and candidate.exists() else value
        for pattern, profile in self.profile_rules.items():
            if fnmatch.fnmatch(path.name.lower(), pattern.lower()):
                return profile
        return None


def load_settings(home: Home) -> Settings:
    """Read ``$HOME/homerisk.toml`` (optional) and apply the environment overrides."""
    path = home.root / CONFIG_NAME
    data: dict = {}
    if path.exists():
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8"))
        except tomllib.TOMLDecodeError as err:
            raise UserError(f"The configuration {path} is not valid TOML ({err}).") from err
        except RecursionError:
            raise UserError(f"The configuration {path} nests arrays or tables too deeply to read.") from None
    fetch, rebuild = data.get("fetch", {}), data.get("rebuild", {})
    policy = FetchPolicy(**{k: fetch[k] for k in ("attempts", "backoff_s", "backoff_max_s", "timeout_s",
                                                  "connect_timeout_s") if k in fetch})
    user_rules = rebuild.get("profiles", {})  # the user's rules come first, then the defaults
    rules = {**user_rules, **{k: v for k, v in DEFAULT_PROFILE_RULES.items() if k not in user_rules}}
    sources = rebuild.get("sources", [])
    if os.environ.get("HOMERISK_REBUILD_SOURCES") is not None:
        sources = [s for s in os.environ["HOMERISK_REBUILD_SOURCES"].split(",") if s.strip()]
    if isinstance(sources, str) or not all(isinstance(s, str) for s in sources):
        raise UserError(f"rebuild.sources in {path} must be a list of URLs or neiss:YEAR strings.")
    return Settings(
        neiss_url=os.environ.get(NEISS_URL_ENV) or fetch.get("neiss_url") or NEISS_URL_TEMPLATE,
        fetch_policy=policy,
        sources=tuple(s.strip() for s in sources),
        cron=os.environ.get("HOMERISK_REBUILD_CRON") or rebuild.get("cron") or DEFAULT_CRON,
        timezone=rebuild.get("timezone", "UTC"),
        profile_rules=rules,
        build_params=dict(data.get("priors", {})),
    )


def inbox_exports(inbox: Path) -> list[Path]:
    """Export files in the inbox (not hidden, not sidecars, not partial downloads), sorted by name."""
    if not inbox.exists():
        return []
    return sorted(p for p in inbox.iterdir()
                  if p.is_file() and not p.name.startswith(".") and p.suffix.lower() in EXPORT_SUFFIXES)
