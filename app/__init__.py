"""The browser supervisor (issue 4)."""
