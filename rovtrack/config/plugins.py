"""``kind: python``: a controller or an estimator from the user's own file or package.

``target`` is ``FILE.py:Class`` (a path relative to the scenario file's folder, or absolute)
or ``package.module:Class``; ``options`` are keyword arguments of the class's constructor.
Both are checked when the scenario is validated: the file or module is imported, the class
must have the interface's methods, and it is constructed once with ``options``; every failure
is a :class:`~rovtrack.config.ConfigError` naming ``controller.target`` /
``controller.options`` (or ``estimator.``). The resolved configuration records a file target
by its absolute path, so a log's config runs again from anywhere.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import inspect
import sys
from pathlib import Path
from typing import Any, ClassVar, Literal

from pydantic import BaseModel, Field, ValidationInfo, field_validator

from rovtrack._types import STRICT


def _base_dir(info: ValidationInfo) -> Path:
    ctx = info.context if isinstance(info.context, dict) else {}
    return Path(ctx.get("base_dir") or ".")


def _class_of(target: str, info: ValidationInfo) -> type:
    """:func:`load_class`, once per target and validation: the target and the options
    validators share the imported class through the validation context (without one, each
    imports it)."""
    ctx = info.context if isinstance(info.context, dict) else None
    cache: dict[str, type] = {} if ctx is None else ctx.setdefault("plugin_classes", {})
    klass = cache.get(target)
    if klass is None:
        klass = cache[target] = load_class(target)
    return klass


def resolve_target(target: str, base_dir: Path) -> str:
    """``target`` with a file path made absolute (relative to ``base_dir``); checks its form."""
    module, sep, name = target.rpartition(":")
    if not sep or not module or not name.isidentifier():
        raise ValueError(f"'{target}': expected FILE.py:Class or package.module:Class")
    if module.endswith(".py"):
        path = Path(module).expanduser()
        path = (path if path.is_absolute() else base_dir / path).resolve()
        if not path.is_file():
            raise ValueError(f"no file {path} (a FILE.py path is relative to the scenario file's folder)")
        return f"{path}:{name}"
    return target


def load_class(target: str) -> type:
    """Import the class of a resolved ``target`` (a file is imported under a module name
    derived from its path, so two files of the same name do not collide)."""
    module_name, _, name = target.rpartition(":")
    try:
        if module_name.endswith(".py"):
            path = Path(module_name)
            digest = hashlib.sha256(str(path).encode()).hexdigest()[:12]
            spec = importlib.util.spec_from_file_location(f"rovtrack_plugin_{path.stem}_{digest}", path)
            if spec is None or spec.loader is None:
                raise ValueError(f"{path} cannot be imported as Python")
            module = importlib.util.module_from_spec(spec)
            sys.modules[spec.name] = module  # dataclasses and pickling look modules up here
            spec.loader.exec_module(module)
        else:
            module = importlib.import_module(module_name)
    except ValueError:
        raise
    except Exception as exc:  # the user's module failed to import: say how
        raise ValueError(f"importing {module_name} raised {type(exc).__name__}: {exc}") from None
    cls = getattr(module, name, None)
    if not isinstance(cls, type):
        raise ValueError(f"{module_name} has no class {name!r}")
    return cls


class PythonComponent(BaseModel):
    """A class of the user's (see :mod:`rovtrack.config.plugins`)."""

    model_config = STRICT
    kind: Literal["python"] = "python"
    target: str = Field(
        description="FILE.py:Class (relative to the scenario file's folder) or package.module:Class"
    )
    options: dict[str, Any] = Field(
        default_factory=dict, description="keyword arguments of the class's constructor"
    )
    #: methods (and attributes of an instance) the interface requires
    methods: ClassVar[tuple[str, ...]] = ("reset", "make_step")
    attributes: ClassVar[tuple[str, ...]] = ()

    @field_validator("target")
    @classmethod
    def _check_target(cls, target: str, info: ValidationInfo) -> str:
        resolved = resolve_target(target, _base_dir(info))
        klass = _class_of(resolved, info)
        missing = [m for m in cls.methods if not callable(getattr(klass, m, None))]
        if missing:
            raise ValueError(
                f"{klass.__name__} does not satisfy the interface: no method {', '.join(missing)} "
                f"(needs {', '.join(cls.methods)}; docs/DEVELOPING.md)"
            )
        return resolved

    @field_validator("options")
    @classmethod
    def _check_options(cls, options: dict[str, Any], info: ValidationInfo) -> dict[str, Any]:
        target = info.data.get("target")
        if target is None:  # the target is invalid: reported on its own
            return options
        klass = _class_of(target, info)
        try:
            inspect.signature(klass).bind(**options)
        except TypeError as exc:
            raise ValueError(f"{exc} (the options are keyword arguments of {klass.__name__})") from None
        except ValueError:  # no signature to inspect (a builtin): construction below decides
            pass
        try:
            instance = klass(**options)
        except Exception as exc:
            raise ValueError(f"{klass.__name__}(**options) raised {type(exc).__name__}: {exc}") from None
        for a in cls.attributes:
            v = getattr(instance, a, None)
            if not isinstance(v, int) or isinstance(v, bool) or v < 0:
                raise ValueError(
                    f"{klass.__name__}.{a} must be a non-negative int (got {v!r}): how many "
                    "future reference poses the controller reads"
                )
        return options

    def build(self) -> Any:
        """A new instance of the class."""
        return load_class(self.target)(**self.options)


class PythonController(PythonComponent):
    """Your controller class: ``preview``, ``reset(setup)``, ``make_step(t, estimate, ref, tau_prev)``."""

    attributes: ClassVar[tuple[str, ...]] = ("preview",)


class PythonEstimator(PythonComponent):
    """Your estimator class: ``reset(setup, y0)``, ``make_step(t, y, tau_prev)``."""
