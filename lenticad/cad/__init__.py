"""Printable geometry: profiles, exact B-rep, meshes, strips, files."""
