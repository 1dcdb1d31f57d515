"""The executable proofs of Propositions 1 and 2, with their report sections.

Each step is built from the symbolic model and checked. The scripts in the
repository's ``proofs/`` folder are thin entry points over these modules.
"""
