"""The session's record: the MCAP format and its reader, the recorder process, and the summary of a motion."""
