"""`texprep view`: the interactive page on texprep's own shaders (docs/view.md)."""
