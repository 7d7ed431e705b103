"""The campaign file's model (pydantic, strict) and its validation messages.

:class:`CampaignFile` is what a campaign YAML may contain (see :mod:`silowf.campaign.spec` for the format);
:class:`Token` restricts strings that reach a batch script or a command line; :func:`format_error` turns a
pydantic ``ValidationError`` into the one-line refusal (exit 2) naming each key and what is allowed.
"""

from __future__ import annotations

import difflib
import re
from dataclasses import dataclass
from typing import Annotated, Any, Literal, Union, get_args

from pydantic import (BaseModel, ConfigDict, Discriminator, Field, GetCoreSchemaHandler, StrictInt, Tag,
                      ValidationError, field_validator)
from pydantic_core import core_schema

from ..scene import Range

RUN_TIME = Range(0.0, 1e7, "s")  # per-run time limits
HALF_WIDTH = Range(0.0, 10.0)    # adaptive repeats: target CI half-width of a flow-rate ratio


@dataclass(frozen=True)
class Token:
    """The whole value of a str field must match ``pattern`` (ASCII): for values that reach a batch script or
    a command line, where a newline, ``;`` or ``$(…)`` would become a directive or a command of its own. As the
    metadata of ``Annotated[str, Token(...)]`` it validates a model field."""

    pattern: str
    what: str

    def check(self, v: str) -> str:
        if not re.fullmatch(self.pattern, v, re.ASCII):
            raise ValueError(f"must be {self.what} (got {v!r})")
        return v

    def __get_pydantic_core_schema__(self, source: Any, handler: GetCoreSchemaHandler) -> core_schema.CoreSchema:
        return core_schema.no_info_after_validator_function(self.check, handler(source))


_VAR = r"\$[A-Za-z_][A-Za-z0-9_]*|\$\{[A-Za-z_][A-Za-z0-9_]*\}"
BATCH_NAME = Token(r"[A-Za-z0-9_][A-Za-z0-9_.+@-]{0,127}",
                   "a name of letters, digits and '_', '.', '+', '@', '-' (at most 128)")
BATCH_PATH = Token(rf"(?:[A-Za-z0-9_./+@%~:-]|{_VAR}){{1,1024}}",
                   "a path of letters, digits, '_', '.', '/', '+', '@', '%', '~', ':', '-' and $VAR / ${VAR} "
                   "(no spaces, quotes, ';', '$(…)' or newlines)")
SHELL_LINE = Token(r"[^\x00-\x08\x0a-\x1f\x7f]{0,4096}", "one line of shell (no newline or control characters)")
DIRECTIVE = Token(r"-{1,2}[A-Za-z][A-Za-z0-9_-]*(?:[ =][A-Za-z0-9_.:,=/@+%-]+)*",
                  "a batch option like '--exclusive', '--gres=gpu:1' or '-l nodes=1:ppn=16' (letters, digits, "
                  "'_.:,=/@+%-'; no newline, quotes, ';' or '$')")
MEMORY = Token(r"[0-9]+(\.[0-9]+)? ?([kKmMgGtTpP]i?[bB]?)?", "a size like '64GB' or '4.5 GiB'")
WALLTIME = Token(r"([0-9]+-)?[0-9]{1,3}:[0-9]{2}(:[0-9]{2})?", "HH:MM:SS or D-HH:MM:SS")
INTERFACE = Token(r"[A-Za-z0-9_.:-]{1,64}", "a network interface name like 'ib0'")
SCHEDULER = Token(r"(?:(?:tcp|tls|ucx|ws|wss)://)?(?:[A-Za-z0-9_.-]+|\[[0-9A-Fa-f:.]+\])(?::[0-9]{1,5})?",
                  "a Dask scheduler address like 'tcp://host:8786'")


# ---------------------------------------------------------------------------------------------------
# File model


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


Overrides = dict[str, Any]


class ExecutorSpec(_Strict):
    """How runs are executed. ``kind`` local: subprocesses on this machine; dask: a Dask scheduler."""

    kind: Literal["local", "dask"] = "local"
    max_parallel: StrictInt | None = Field(default=None, description="runs at once (local); default cores // ranks")
    scheduler: Annotated[str, SCHEDULER] | None = Field(default=None,
                                                        description="Dask scheduler address (tcp://host:8786)")
    wall_time_limit_s: Annotated[float, RUN_TIME] | None = Field(default=None, description="per-run wall-time limit")
    hang_timeout_s: Annotated[float, RUN_TIME] | None = Field(default=600.0,
                                                              description="per-run: stop if the engine is silent")
    mpi_launcher: str | None = Field(default=None, description="MPI launcher for runs on several ranks, {np} = "
                                     "ranks: 'srun', 'mpirun -np {np}' (a $SILOWF_MPI_LAUNCHER set where the "
                                     "worker runs wins)")

    @field_validator("max_parallel")
    @classmethod
    def _mp(cls, v):
        if v is not None and not 1 <= v <= 4096:
            raise ValueError(f"must be within 1–4096 (got {v})")
        return v

    @field_validator("mpi_launcher")
    @classmethod
    def _launcher(cls, v):
        from ..engines.liggghts.runtime import launcher_problem

        why = None if v is None else launcher_problem(v)
        if why:
            raise ValueError(why)
        return v

    def run_limits(self) -> dict[str, Any]:
        """What every run of the campaign is started with (the job files' keys, :meth:`Store.write_plan`):
        its time limits [s] and, when the file names one, the MPI launcher."""
        limits: dict[str, Any] = {"wall_time_limit_s": self.wall_time_limit_s, "hang_timeout_s": self.hang_timeout_s}
        if self.mpi_launcher is not None:
            limits["mpi_launcher"] = self.mpi_launcher
        return limits


class ClusterSpec(_Strict):
    """A dask-jobqueue batch cluster: one batch job = ``processes`` Dask workers sharing ``cores`` cores."""

    kind: Literal["slurm", "pbs"] = "slurm"
    cores: StrictInt = Field(default=1, description="cores per batch job")
    processes: StrictInt = Field(default=1, description="Dask worker processes per job")
    memory: Annotated[str, MEMORY] = Field(default="4GB", description="memory per job, e.g. '64GB'")
    walltime: Annotated[str, WALLTIME] = Field(default="01:00:00", description="HH:MM:SS")
    queue: Annotated[str, BATCH_NAME] | None = None
    account: Annotated[str, BATCH_NAME] | None = None
    jobs: StrictInt = Field(default=1, description="batch jobs to start (cluster.scale(jobs=…))")
    job_script_prologue: list[Annotated[str, SHELL_LINE]] = Field(
        default_factory=list, description="shell lines before the worker, one per item, run as written")
    job_extra_directives: list[Annotated[str, DIRECTIVE]] = Field(default_factory=list,
                                                                  description="extra #SBATCH/#PBS lines")
    python: Annotated[str, BATCH_PATH] | None = Field(default=None, description="python on the compute nodes")
    interface: Annotated[str, INTERFACE] | None = None
    local_directory: Annotated[str, BATCH_PATH] | None = None
    log_directory: Annotated[str, BATCH_PATH] | None = None

    @field_validator("cores", "processes", "jobs")
    @classmethod
    def _count(cls, v):
        if not 1 <= v <= 100_000:
            raise ValueError(f"must be within 1–100000 (got {v})")
        return v


class AdaptiveRepeats(_Strict):
    """``repeats: {min, max, until_ci_halfwidth, step}``: seeds added to a case until the 95 % CI half-width of the
    primary trend test's ratio (:mod:`silowf.campaign.trend`) is at most ``until_ci_halfwidth``, or the case has
    ``max`` seeds; the rule is :func:`silowf.campaign.adaptive.decide`. Ranges are checked in
    :mod:`silowf.campaign.spec` (they share its MAX_REPEATS)."""

    min: StrictInt = Field(description="seeds run first (the floor); at least 2, a CI needs two ratios")
    max: StrictInt = Field(description="seed cap")
    until_ci_halfwidth: Annotated[float, HALF_WIDTH] = Field(
        description="target half-width of the Student-t 95 % CI of the late/early flow-rate ratio (dimensionless)")
    step: StrictInt = Field(default=1, description="seeds added per decision")


#: ``repeats:`` is a count, or a mapping for adaptive repeats (one discriminated union: one error per mistake).
#: The tags appear in pydantic's error locations; :func:`format_error` drops them.
_COUNT, _ADAPTIVE = "<count>", "<adaptive>"
Repeats = Annotated[Union[Annotated[StrictInt, Tag(_COUNT)], Annotated[AdaptiveRepeats, Tag(_ADAPTIVE)]],
                    Discriminator(lambda v: _ADAPTIVE if isinstance(v, (dict, AdaptiveRepeats)) else _COUNT)]


class OverrideSpec(_Strict):
    where: Overrides = Field(default_factory=dict)
    set: Overrides = Field(default_factory=dict)
    repeats: Repeats | None = None
    seeds: list[StrictInt] | None = None


class BlockSpec(_Strict):
    """One sweep block: its cases are (cases or [{}]) × zip groups × grid, each with the block's set."""

    name: str | None = None
    set: Overrides = Field(default_factory=dict)
    grid: dict[str, list[Any]] = Field(default_factory=dict)
    zip: dict[str, list[Any]] | list[dict[str, list[Any]]] = Field(default_factory=dict)
    cases: list[Overrides] = Field(default_factory=list)
    repeats: Repeats | None = None
    seeds: list[StrictInt] | None = None


class CampaignFile(_Strict):
    name: str | None = None
    description: str | None = None
    base: str | dict[str, Any]
    set: Overrides = Field(default_factory=dict)
    grid: dict[str, list[Any]] = Field(default_factory=dict)
    zip: dict[str, list[Any]] | list[dict[str, list[Any]]] = Field(default_factory=dict)
    cases: list[Overrides] = Field(default_factory=list)
    repeats: Repeats = 1
    seeds: list[StrictInt] | None = None
    sweeps: list[BlockSpec] | None = None
    overrides: list[OverrideSpec] = Field(default_factory=list)
    exclude: list[Overrides] = Field(default_factory=list)
    ranks_per_run: StrictInt = 1
    executor: ExecutorSpec = Field(default_factory=ExecutorSpec)
    cluster: ClusterSpec | None = None
    study: str | None = Field(default=None, description="the study whose report products `campaign report` adds "
                                                         "(silowf.studies.registry; default silo-discharge)")

    @field_validator("study")
    @classmethod
    def _study(cls, v):
        from ..studies.registry import STUDIES  # here, not above: the studies import the campaign package

        if v is not None and v not in STUDIES:
            raise ValueError(f"{v!r} is not a known study (known: {', '.join(STUDIES)})")
        return v

    @field_validator("name")
    @classmethod
    def _name(cls, v):
        if v is not None and not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,47}", v):
            raise ValueError("must be 1–48 characters of letters, digits, '_', '.', '-'")
        return v

    @field_validator("ranks_per_run")
    @classmethod
    def _ranks(cls, v):
        if not 1 <= v <= 256:
            raise ValueError(f"must be within 1–256 (got {v})")
        return v


# ---------------------------------------------------------------------------------------------------
# Validation messages


def format_error(err: ValidationError, source: str) -> str:
    lines = []
    for e in err.errors():
        loc_parts = [str(p) for p in e["loc"] if p not in (_COUNT, _ADAPTIVE)]
        loc = ".".join(loc_parts)
        msg = e["msg"].removeprefix("Value error, ")
        if e["type"] == "extra_forbidden":
            model = _campaign_model_at(loc_parts[:-1])
            allowed = sorted(model.model_fields) if model else []
            close = difflib.get_close_matches(loc_parts[-1], allowed, n=1)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            lines.append(f"{loc}: unknown key{hint} (allowed: {', '.join(allowed)})")
        elif e["type"] == "literal_error":
            lines.append(f"{loc}: {e.get('input')!r} is not allowed; {msg}")
        else:
            inp = e.get("input")
            shown = "" if isinstance(inp, (dict, list)) or e["type"] == "value_error" else f" (got {inp!r})"
            lines.append(f"{loc}: {msg}{shown}")
    # Union types report one line per alternative; keep the message short.
    seen, uniq = set(), []
    for ln in lines:
        if ln not in seen:
            seen.add(ln)
            uniq.append(ln)
    return f"{source}: " + "; ".join(uniq[:6]) + (f"; … ({len(uniq) - 6} more)" if len(uniq) > 6 else "")


def _campaign_model_at(parts: list[str]) -> type[BaseModel] | None:
    model: type[BaseModel] | None = CampaignFile
    for p in parts:
        if model is None:
            return None
        if p.isdigit():
            continue
        if p not in model.model_fields:
            return None
        model = _model_in(model.model_fields[p].annotation)
    return model


def _model_in(ann: Any) -> type[BaseModel] | None:
    """The first pydantic model inside an annotation (through Optional, unions, lists and Annotated)."""
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return ann
    return next((m for a in get_args(ann) if (m := _model_in(a)) is not None), None)
