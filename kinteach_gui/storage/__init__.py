"""Workspace, recordings, motion files and their importers/exporters (no Qt)."""
