"""Presentation: tables, `info` descriptions and figures."""
