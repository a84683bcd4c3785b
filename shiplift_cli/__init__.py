"""shiplift: autonomous load handling between ship and shore (the library).

Everything a user can import lives here. The library never prints or exits: it returns result
objects and raises :class:`shiplift_cli.errors.ShipliftError` subclasses. The CLI lives in
``shiplift_cli.commands`` (the ``commands/`` folder of the repository).
"""

__version__ = "0.1.0"
