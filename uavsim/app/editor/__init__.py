"""The map editor of ``uavsim edit`` (see ``uavsim.app.edit_cmd`` and docs/EDITOR.md)."""
