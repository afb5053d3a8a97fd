"""The paper's model: Fruchterman-Reingold relaxation (Somlo), with its constants."""
