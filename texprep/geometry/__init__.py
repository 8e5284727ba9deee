"""Geometry: mesh I/O, UV projections, xatlas unwrap, tangents."""
