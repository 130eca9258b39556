"""Tests of the doors world (a package so that its ``reference`` module has its own name)."""
