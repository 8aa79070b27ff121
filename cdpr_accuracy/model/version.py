"""The package version, printed by ``cdpr-accuracy --version`` (README, "Command line");
package.xml and setup.py carry the same (a test checks it).
"""

__version__ = "0.1.0"
