"""Errors raised for invalid model input.

Every error names the object and the field it refers to, so that a message reaching a
user from the CLI or from an FMU log tells them what to change.
"""

from __future__ import annotations


class InputError(ValueError):
    """Invalid user input: a parameter, a table, a file or a scenario field."""


class ParameterError(InputError):
    """A model parameter is out of range, not finite or of the wrong shape.

    Attributes
    ----------
    owner : str
        The parameter object, e.g. ``"QuarterCarParameters"``.
    field : str
        The field name, e.g. ``"m_c"``.
    """

    def __init__(self, owner: str, field: str, problem: str):
        self.owner = owner
        self.field = field
        super().__init__(f"{owner}.{field}: {problem}")
