"""The thin typed adapter over pymavlink; nothing outside this package imports pymavlink."""
