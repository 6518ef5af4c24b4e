"""dmt's command line: ``dmt plugins``, ``dmt export`` and the commands later issues add.

Importing this package loads no plugin and imports no torch; plugins load on first use.
"""

from dmt_core import __version__

__all__ = ["__version__"]
