"""The shipped YAML configs (vehicles/, controllers/, scenarios/, agents/).

Installed as the resource package ``hubev_gym.configs`` (pyproject.toml maps this folder there)
and read through :func:`hubev_gym.config.files.config_dir`; no Python code lives here.
"""
