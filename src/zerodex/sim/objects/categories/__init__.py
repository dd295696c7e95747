"""Built-in object categories, one module per group; importing a module registers its categories."""
