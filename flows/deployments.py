"""The deployments ``homerisk serve`` serves: a cron-scheduled ``rebuild`` (default nightly, 03:00 UTC).

:func:`deployment_specs` is plain data (what ``serve --list`` prints, without starting anything);
:func:`build_deployments` turns it into Prefect ``RunnerDeployment`` objects for ``prefect.serve``.
"""
from __future__ import annotations

import importlib
from dataclasses import asdict, dataclass, field

from warehouse.errors import UserError
from warehouse.home import Home

from flows.settings import load_settings


@dataclass(frozen=True)
class DeploymentSpec:
    name: str
    flow: str                 # the flow's name
    entry: str                # "module:attribute" of the flow object
    cron: str | None
    timezone: str
    parameters: dict = field(default_factory=dict)
    description: str = ""

    @property
    def full_name(self) -> str:
        return f"{self.flow}/{self.name}"


def validate_cron(cron: str) -> str:
    """Five cron fields, checked by Prefect's own validator, or a UserError."""
    from prefect.schedules import validate_cron_string  # lazy: keeps 'serve --list' from loading Prefect (~1.3 s)

    try:
        if len(cron.split()) != 5:
            raise ValueError(cron)
        validate_cron_string(cron)
    except ValueError:
        raise UserError(f"The schedule {cron!r} is not a five-field cron expression such as \"0 3 * * *\".") from None
    return cron


def deployment_specs(home: Home, cron: str | None = None) -> list[DeploymentSpec]:
    """What is served for ``home``: ``rebuild`` on ``cron`` (else the configured one, else nightly)."""
    settings = load_settings(home)
    schedule = validate_cron(cron or settings.cron)
    return [DeploymentSpec(
        name="rebuild", flow="rebuild", entry="flows.rebuild_flow:rebuild_flow", cron=schedule,
        timezone=settings.timezone, parameters={"home": str(home.root), "fetch": True},
        description="Fetch the configured sources, ingest new inbox files, build priors, write the report.")]


def describe(specs: list[DeploymentSpec]) -> list[dict]:
    return [{**asdict(s), "full_name": s.full_name,
             "schedule": {"cron": s.cron, "timezone": s.timezone} if s.cron else None} for s in specs]


def build_deployments(specs: list[DeploymentSpec]) -> list:
    """Prefect ``RunnerDeployment`` objects for :func:`prefect.serve`."""
    from prefect.deployments.runner import EntrypointType  # lazy: keeps 'serve --list' from loading Prefect (~1.3 s)
    from prefect.schedules import Cron

    deployments = []
    for spec in specs:
        module, attr = spec.entry.split(":")
        flow = getattr(importlib.import_module(module), attr)
        deployments.append(flow.to_deployment(
            name=spec.name, parameters=spec.parameters, description=spec.description, tags=["homerisk"],
            paused=False,  # serve pauses it at shutdown (no late runs pile up); serving again resumes it
            schedule=Cron(spec.cron, timezone=spec.timezone) if spec.cron else None,
            entrypoint_type=EntrypointType.MODULE_PATH))  # importable from any working directory
    return deployments
