"""Puts tests/ on the import path, so that every test module can use tests/waiting.py."""
