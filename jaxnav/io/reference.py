"""Print the configuration reference (Markdown) generated from the field table:
``python -m jaxnav.io.reference > docs/config.md``."""

from ._fields import config_reference

if __name__ == "__main__":
    print(config_reference())
