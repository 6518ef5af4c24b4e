"""dmt's builtin plugins, one sub-package per plugin type.

They are registered through the ``dmt`` entry-point group declared in dmt-sketch's
``pyproject.toml``, exactly as a third-party package registers its own.
"""
