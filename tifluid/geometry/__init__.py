"""Geometry: plain numpy functions over vertex and face arrays, one home for each formula."""
