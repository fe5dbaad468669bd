"""The generators of the ShapeNet-style family, one module per way of building a shape
(`gnp.objects.procedural` lists them by kind)."""
