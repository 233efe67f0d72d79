"""The glovebox supervisor's command line."""
