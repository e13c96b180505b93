# Knowledge retrieved from the YE-KG for one instruction (coarse stage) and, while navigating,
# for the current view (fine stage). Published on /ste_vln/knowledge.

# stamp: when the retrieval was done; frame_id: unused.
std_msgs/Header header

# The original instruction I.
string instruction

# The augmented instruction I' = [I; <EVENT>; T1; ...; <SCENE>; Tk] given to the policy.
string augmented_instruction

# Coarse stage: top-K events and scenes by cosine similarity to the instruction, best first.
KnowledgeEvent[] seeds

# Coarse stage: ids of every node of the expanded subgraph (seeds and the nodes reachable
# from them along directed succession edges, within the depth and size limits), ascending.
uint32[] subgraph_node_ids

# Fine stage: the predicted next events (successors of the best-matching events for the
# current view), best first; empty before the first fine retrieval.
KnowledgeEvent[] predicted_events

# Fine stage: the tail event reached by following the succession links among the
# retrieved events; only meaningful when has_tail_event is true.
bool has_tail_event
KnowledgeEvent tail_event
