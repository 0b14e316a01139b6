"""fallctl: post-impact adaptive compliance for humanoid falls, on Drake."""

__version__ = "0.1.0"
