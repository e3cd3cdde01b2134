"""Convex geometry: elements and packed bodies, link bodies, scenes, allowed-collision rules."""
