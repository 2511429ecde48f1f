"""The map editor of ``uavsim edit`` (its whole run: ``app``; see docs/EDITOR.md)."""
