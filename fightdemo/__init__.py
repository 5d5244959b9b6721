"""fightdemo: neural animation layering for martial-arts fighters."""

__version__ = "0.1.0"
