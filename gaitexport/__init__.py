"""gaitexport: plausible bipedal walks for any skeleton from a database of real motion capture.

The method is Pronost, Dumont, Berillon & Nicolas (2005), "Morphological and stance
interpolations in database for simulating bipedalism of virtual humans", The Visual Computer 21.
Importing the package does nothing but import.
"""

__version__ = "0.1.0"
__all__ = ["__version__"]
