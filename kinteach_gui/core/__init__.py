"""Types shared by every layer: errors, choices, resource paths. No Qt, no robot libraries."""
