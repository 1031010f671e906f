"""The ``npam`` command and its sub-commands (the top layer: it may import every other)."""
