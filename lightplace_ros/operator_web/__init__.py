"""The operator page (``lightplace operator --web``): see ``server.py``."""
