# One image for every hsgnav service; compose.yaml picks the command.
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1 PIP_NO_CACHE_DIR=1
WORKDIR /app
COPY pyproject.toml README.md ./
COPY hsgnav ./hsgnav
COPY services ./services
RUN pip install .
VOLUME /data
CMD ["hsgnav", "--help"]
