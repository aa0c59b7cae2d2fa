"""TAP-Net (PyTorch) and the TAP-Vid formats, query sampling and metrics (``model.tapvid``).

Never imports ``server``; ``model.tapvid`` is pure numpy and importable without torch.
"""
