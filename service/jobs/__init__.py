"""Jobs: the store (SQL through SQLAlchemy), the artifact files, the context a process runs in, the job function.

No web framework here: worker processes import this room, the API imports it too.
"""
