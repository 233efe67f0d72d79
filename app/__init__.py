"""The browser supervisor: the GUI (viser), its rules, and its session on the bus."""
