"""Reproductions of the thesis' studies, one module per chapter (results as dicts, optional figures).

Submodules are imported on demand (``from softlanding.thesis import chapter5``) so that importing
this package stays cheap.
"""
