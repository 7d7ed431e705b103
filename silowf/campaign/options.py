"""How a campaign is run: the typed options of :func:`silowf.campaign.run_campaign` and the run function.

:class:`CampaignOptions` is what ``silowf campaign run``'s flags (and the Python API's keywords) become;
:class:`RunnerRef` names the function each worker runs a run with (:func:`silowf.runner.run_scene` unless a
test or a study gives its own). Workers are separate processes, so a runner crosses the process boundary as
the text ``module:function`` (:meth:`RunnerRef.to_arg` / :meth:`RunnerRef.from_arg`) and nowhere else.
"""

from __future__ import annotations

import enum
import importlib
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

from ..errors import InputError


class ExecutorKind(str, enum.Enum):
    """Where the runs go: subprocesses on this machine, or tasks on a Dask cluster."""

    LOCAL = "local"
    DASK = "dask"


def _dotted(name: str) -> bool:
    return bool(name) and all(part.isidentifier() for part in name.split("."))


@dataclass(frozen=True)
class RunnerRef:
    """A function with :func:`silowf.runner.run_scene`'s signature, named by its module and its (qualified) name;
    InputError naming ``--runner`` unless both are dotted Python names."""

    module: str
    function: str

    def __post_init__(self) -> None:
        if not (_dotted(self.module) and _dotted(self.function)):
            raise InputError(f"--runner: give module:function, each a dotted Python name (got {self.to_arg()!r})")

    @classmethod
    def from_arg(cls, text: str) -> "RunnerRef":
        """The runner of the worker's ``--runner module:function``."""
        module, _, function = text.partition(":")
        return cls(module, function)

    @classmethod
    def of(cls, function: Callable[..., Any]) -> "RunnerRef":
        """The reference to a module-level function (importable by the workers)."""
        return cls(function.__module__, function.__qualname__)

    def to_arg(self) -> str:
        return f"{self.module}:{self.function}"

    def load(self) -> Callable[..., Any]:
        """Import the module and return the function."""
        obj: Any = importlib.import_module(self.module)
        for part in self.function.split("."):
            obj = getattr(obj, part)
        if not callable(obj):
            raise InputError(f"--runner: {self.to_arg()} is not a function")
        fn: Callable[..., Any] = obj
        return fn


#: The real runner: the scene through its engine into the run directory.
RUN_SCENE = RunnerRef("silowf.runner", "run_scene")


@dataclass(frozen=True)
class CampaignOptions:
    """How :func:`~silowf.campaign.run_campaign` runs a campaign (``silowf campaign run``'s flags).

    ``executor``: None takes the campaign file's ``executor.kind`` (dask when a client is given);
    ``scheduler``: a Dask scheduler address (dask only); ``max_parallel``: runs at once (None: the file's, else
    cores // ranks_per_run); ``cores``: the cores the local executor shares out (None: ``os.cpu_count()``);
    ``retry_failed``: redo runs that failed before; ``runner``: the function a worker runs each run with;
    ``check``: check the engines before anything runs (None: with the real runner on the local executor);
    ``extra_path``: folders prepended to the workers' PYTHONPATH; ``sweeps``: run only the runs of the sweep
    blocks with these names (empty: all); ``progress``: the status line on stderr; ``on_change``: called
    whenever ``summary.csv`` was rewritten.
    """

    executor: ExecutorKind | None = None
    scheduler: str | None = None
    max_parallel: int | None = None
    cores: int | None = None
    retry_failed: bool = False
    runner: RunnerRef = RUN_SCENE
    check: bool | None = None
    extra_path: Sequence[str] = ()
    sweeps: Sequence[str] = ()
    progress: bool = True
    on_change: Callable[[], None] | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.runner, RunnerRef):
            raise TypeError(f"runner: a RunnerRef (RunnerRef.of(function)), not {type(self.runner).__name__}")
        object.__setattr__(self, "extra_path", tuple(self.extra_path))
        object.__setattr__(self, "sweeps", tuple(self.sweeps))
        if self.executor is not None:
            object.__setattr__(self, "executor", ExecutorKind(self.executor))

    def executor_kind(self, file_kind: str, client: Any = None) -> ExecutorKind:
        """The executor to use: ``executor``, else dask with a ``client``, else the file's ``executor.kind``;
        InputError if a scheduler is given to the local executor."""
        kind = self.executor or (ExecutorKind.DASK if client is not None else ExecutorKind(file_kind))
        if self.scheduler and kind is not ExecutorKind.DASK:
            raise InputError("--scheduler: only with --executor dask")
        return kind
