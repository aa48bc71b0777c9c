"""The version of activegear, in a module of its own so that every module can read it without
importing the package's API (activegear/__init__.py imports the app lazily)."""
__version__ = "0.1.0"
