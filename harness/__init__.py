"""acc-harness: closed-loop evaluation of radar angle verification (TW I470257) for ACC."""

__version__ = "0.1.0"
