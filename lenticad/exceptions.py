"""Errors a user can cause. The CLI prints their message on one line and exits with code 2."""

from __future__ import annotations


class LenticadError(Exception):
    """Base class of every error caused by user input (files, parameters, impossible prints)."""


class LightFieldError(LenticadError):
    """A light field could not be read or is not valid."""


class ProfileError(LenticadError):
    """A print profile is missing, unreadable, or has an invalid field."""


class LayoutError(LenticadError):
    """A layout file is missing, unreadable, of an unknown schema, or inconsistent."""


class ParameterError(LenticadError):
    """A parameter (CLI option or API argument) is out of its valid range."""
