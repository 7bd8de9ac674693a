import os
import sys

# Example plants and the reference are importable as "tests.<module>" (user-plant path test).
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
