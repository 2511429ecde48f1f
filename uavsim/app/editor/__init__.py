"""The map editor of ``uavsim edit`` (see ``uavsim.app.commands.edit`` and docs/EDITOR.md)."""
