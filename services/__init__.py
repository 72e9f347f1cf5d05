"""hsgnav services: one package per process; each imports the shared hsgnav package only."""
