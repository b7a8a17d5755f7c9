"""Small torch building blocks shared by plugins (normalisers)."""
