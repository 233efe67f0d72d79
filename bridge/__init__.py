"""The Valkyrie bridge (issue 3)."""
