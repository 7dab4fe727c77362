"""The one renderer of bezsurf's views (no Textual import): scenes in, coloured text out."""
