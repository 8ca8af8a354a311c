"""Flight engines. All of them run the same core objects in the same order at the same rates."""
