"""Session records: an embedded SQLite database of patients, exercises, calibrations and sessions."""

from rehablfd.store.db import (
    LOG_COLUMNS,
    SCHEMA_VERSION,
    SessionStore,
    default_db_path,
)

__all__ = ["LOG_COLUMNS", "SCHEMA_VERSION", "SessionStore", "default_db_path"]
