"""Data: the schema, the LeRobot-v3 reader and writer, training views and torch datasets."""
