"""flatpack: from a furniture mesh to a kit a workshop can cut and assemble.

The pipeline reads like a compiler front end (see docs/architecture.md):

    load_mesh -> orient -> voxelize -> lex -> contacts -> parse -> infer -> joints
              -> build -> export

Each stage is one module with one public function taking the previous stage's
record (``flatpack.records``) and returning the next one.
"""

__version__ = "0.1.0"
