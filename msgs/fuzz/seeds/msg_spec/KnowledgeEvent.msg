# One node of the YE-KG event knowledge graph, as retrieved for an instruction.

# Node labels: values of `label`.
uint8 EVENT=0  # a room-to-room transition: source_room -> action -> target_room
uint8 SCENE=1  # a static scene description (no movement); action and rooms may be empty

# Node id in the KG (stable across loads of the same KG file).
uint32 id

# EVENT or SCENE.
uint8 label

# Room the event starts in, e.g. "hallway" (empty for most scenes).
string source_room

# Action taken, e.g. "walk through the door on the left" (empty for scenes).
string action

# Room the event ends in, e.g. "kitchen".
string target_room

# Full textual description of the node.
string text

# Retrieval score: cosine similarity to the query (instruction or view), in [-1, 1];
# NaN when the node was reached by graph expansion rather than scored.
float32 score
