"""The add-on's one exception for problems the user can fix (no bpy)."""


class UserError(Exception):
    """A problem the user can fix (no triangles, no active object, ...): an operator shows its
    message as the error report and changes nothing."""
