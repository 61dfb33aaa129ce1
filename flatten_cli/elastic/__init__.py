"""Elastic materials (`--max-strain E`): pieces that are regions of the surface itself, flattened
by libigl (LSCM, then ARAP) so that every flat triangle reaches its 3D shape with principal
stretches within 1 +- E.

    strain      principal stretches of the map from a flat triangle onto its 3D triangle
    flattening  one disc-like piece into the plane (libigl), a seam held at a given flat length
    bands       a grid divided into bands of rows, each as wide as the strain allows
"""
