"""The application layer: trained policies and result cells, one place each."""
