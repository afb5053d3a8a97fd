"""The liquid: potential flow on the surface by boundary elements, with its analytic references."""
