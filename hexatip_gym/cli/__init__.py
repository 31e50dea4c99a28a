"""The installed commands: ``hexatip-evaluate`` (cli/evaluate.py) and ``hexatip-train`` (cli/train.py).

``python -m hexatip_gym.cli.evaluate`` / ``python -m hexatip_gym.cli.train`` are the same; the repository's
top-level ``evaluate.py`` / ``train.py`` are thin shims over them."""
