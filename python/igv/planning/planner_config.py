"""The IGV-RRT planner's parameters as a pydantic model, generated from the C++ field list.

``cpp/igv/planning/planner_config.hpp`` declares every field once (type, name, default, description);
the binding exposes that list as ``igv._core.planning.PlannerConfig.fields()`` and this module builds
:class:`PlannerConfig` from it, so a parameter added in C++ appears here with its default and its
description. The constraints are checked by the C++ ``validate()`` on every construction and
assignment, and a violation is a pydantic ``ValidationError`` carrying the C++ message, which names
the field. The run config (``planner:``) embeds this model.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError, create_model, model_validator

from igv import native_core

_NATIVE = native_core().planning.PlannerConfig
# (name, type, default, description) per field, in the C++ declaration order.
FIELDS: tuple[tuple[str, type, Any, str], ...] = tuple(tuple(f) for f in _NATIVE.fields())


class _PlannerConfigBase(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_assignment=True)

    @model_validator(mode="after")
    def _valid_in_cpp(self) -> _PlannerConfigBase:
        self.to_native()  # raises ValueError naming the field; pydantic reports it as a ValidationError
        return self

    def __setattr__(self, name: str, value: Any) -> None:
        if name not in type(self).model_fields:
            super().__setattr__(name, value)
            return
        previous, fields_set = self.__dict__[name], set(self.model_fields_set)
        try:
            super().__setattr__(name, value)
        except ValidationError:
            # pydantic stores the value before its after-validators run (pydantic issue 7105): a rejected
            # assignment must leave the model as it was.
            self.__dict__[name] = previous
            object.__setattr__(self, "__pydantic_fields_set__", fields_set)
            raise

    def to_native(self) -> Any:
        """The ``igv._core.planning.PlannerConfig`` with these values, validated in C++."""
        native = _NATIVE()
        for name, _, _, _ in FIELDS:
            value = getattr(self, name)
            try:
                setattr(native, name, value)
            except TypeError as exc:  # an int out of the C++ type's range, e.g. a negative seed
                raise ValueError(f"PlannerConfig.{name}: {value!r} does not fit the C++ field") from exc
        native.validate()
        return native

    @classmethod
    def from_native(cls, native: Any) -> PlannerConfig:
        """The model holding the values of a native ``igv._core.planning.PlannerConfig``."""
        return cls(**{name: getattr(native, name) for name, _, _, _ in FIELDS})


PlannerConfig = create_model(
    "PlannerConfig",
    __base__=_PlannerConfigBase,
    __module__=__name__,
    __doc__="IGV-RRT parameters (paper Sec. II-C). Lengths in metres, angles in radians; the fields, "
    "defaults and descriptions are those of cpp/igv/planning/planner_config.hpp.",
    **{name: (kind, Field(default, description=doc)) for name, kind, default, doc in FIELDS},
)
